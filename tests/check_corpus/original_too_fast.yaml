# expect: 5 limit-original: the original cycle of robot 'R1' goes beyond the joint 2 jerk limit
name: corpus
robots:
  - id: R1
    source: {emi: data/too_fast.emi}
