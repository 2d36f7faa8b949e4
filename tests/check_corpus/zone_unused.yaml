# expect: 7 zone-unused: no robot ever enters zone 'far'
name: corpus
robots:
  - id: R1
    source: {emi: data/move.emi}
zones:
  - name: far
    box: {1: [100, 120]}
