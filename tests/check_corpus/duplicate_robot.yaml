# expect: 6 duplicate-id: duplicate robot id 'R1'
name: corpus
robots:
  - id: R1
    source: {emi: data/move.emi}
  - id: R1
    source: {emi: data/move.emi}
