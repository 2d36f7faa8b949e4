# expect: 6 yaml: not valid YAML
name: corpus
robots:
  - id: R1
    source: {emi: data/move.emi}
   weights: [20, 20, 20, 10, 7, 5]
