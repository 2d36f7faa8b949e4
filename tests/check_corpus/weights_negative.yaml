# expect: 6 weights-negative: weight of joint 2 is -20: weights must be >= 0
name: corpus
robots:
  - id: R1
    source: {emi: data/move.emi}
    weights: [20, -20, 20, 10, 7, 5]
