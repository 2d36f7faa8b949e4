# Hard cases every solver configuration is run over (tests/test_retime.py).
# Each case: waypoints (postures in degrees), the original duration of each move, the dwell after
# each move, and the time budget as a factor of the original cycle (1.0 = same cycle time).
# expect: ok | infeasible
- name: single_joint_move
  waypoints: [[0, -90, 90, 0, -90, 0], [60, -90, 90, 0, -90, 0]]
  move_s: [1.2]
  dwell_s: [0.0]
  budget: 1.0
  expect: ok
- name: six_joint_move
  waypoints: [[0, -90, 90, 0, -90, 0], [40, -60, 70, 30, -60, 40]]
  move_s: [1.5]
  dwell_s: [0.0]
  budget: 1.0
  expect: ok
- name: long_standstill_between_moves
  waypoints: [[0, -90, 90, 0, -90, 0], [50, -70, 80, 0, -90, 0], [0, -90, 90, 0, -90, 0]]
  move_s: [1.0, 1.0]
  dwell_s: [3.0, 0.0]
  budget: 1.0
  expect: ok
- name: duplicate_postures_inside_motion
  waypoints: [[0, -90, 90, 0, -90, 0], [30, -80, 85, 10, -90, 0]]
  move_s: [1.0]
  dwell_s: [0.0]
  duplicate_records: [20, 40, 41]
  budget: 1.0
  expect: ok
- name: zero_length_move
  waypoints: [[0, -90, 90, 0, -90, 0], [0, -90, 90, 0, -90, 0], [20, -90, 90, 0, -90, 0]]
  move_s: [0.5, 0.8]
  dwell_s: [0.2, 0.0]
  budget: 1.0
  expect: ok
- name: never_moves
  waypoints: [[0, -90, 90, 0, -90, 0], [0, -90, 90, 0, -90, 0]]
  move_s: [2.0]
  dwell_s: [0.0]
  budget: 1.0
  expect: ok
- name: more_time_than_recorded
  waypoints: [[0, -90, 90, 0, -90, 0], [80, -60, 60, 0, -90, 0], [0, -90, 90, 0, -90, 0]]
  move_s: [1.0, 1.0]
  dwell_s: [0.5, 0.0]
  budget: 1.5
  expect: ok
- name: limits_too_tight_for_budget
  waypoints: [[0, -90, 90, 0, -90, 0], [120, -90, 90, 0, -90, 0]]
  move_s: [1.3]
  dwell_s: [0.0]
  budget: 0.5
  expect: infeasible
