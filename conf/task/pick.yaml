name: pick
commands: null
gripper_offset: 3  # the cpu experiment's data.gripper_offset (conf/experiment/cpu.yaml); chosen on validation (session 34, one object, epoch 19: 27.1 against 18.8% without it)
teacher_frame_subsample: 3  # the teacher trains on every Nth frame; 360 demos of ~54 steps: every 3rd frame
teacher_region_context: 2  # conf/model/teacher.yaml's per-task settings (task=all: conf/task/all.yaml)
teacher_scheduler: none
teacher_query: sentence
teacher_follow_weight: 0.0
teacher_follow_gate: none
teacher_follow_temperature: 1.0
teacher_mil_balance: false
