# expect: 8 schema: expected [min, max]: two numbers
name: corpus
robots:
  - id: R1
    source: {emi: data/move.emi}
zones:
  - name: shared
    box: {2: [-60, -30, 0], 3: [30, 60]}
