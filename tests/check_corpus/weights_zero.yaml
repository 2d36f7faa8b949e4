# expect: 6 weights-zero: all weights are 0: there is nothing to minimise
name: corpus
robots:
  - id: R1
    source: {emi: data/move.emi}
    weights: [0, 0, 0, 0, 0, 0]
