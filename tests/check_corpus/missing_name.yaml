# expect: 2 schema: missing required key 'name'
robots:
  - id: R1
    source: {emi: data/move.emi}
