name: push
# Narrow the run to some commands, e.g. task.commands="[push the blue box from left to right]"
commands: null
gripper_offset: null  # the cpu experiment's data.gripper_offset (conf/experiment/cpu.yaml); push's gripper barely changes after its first steps
teacher_frame_subsample: 3  # the teacher trains on every Nth frame; 240 demos at the cpu scale: every 3rd frame, 5 epochs in about 7 min
teacher_region_context: 2  # conf/model/teacher.yaml's per-task settings (task=all: conf/task/all.yaml)
teacher_scheduler: none
teacher_query: sentence
teacher_follow_weight: 0.0
teacher_follow_gate: none
teacher_follow_temperature: 1.0
teacher_mil_balance: false
