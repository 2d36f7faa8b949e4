# expect: 6 yaml: key 'source' appears twice
name: corpus
robots:
  - id: R1
    source: {emi: data/move.emi}
    source: {emi: data/move.emi}
