# expect: 2 cycle-time: cycle_time_s 0.5 s is shorter than robot 'R1' needs: its fastest feasible cycle is 0.744 s
cycle_time_s: 0.5
name: corpus
robots:
  - id: R1
    model: KR30-3
    source: {emi: data/move.emi}
