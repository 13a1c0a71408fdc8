name: all
commands: null
gripper_offset: null  # the cpu experiment's data.gripper_offset (conf/experiment/cpu.yaml); not measured on task=all
teacher_frame_subsample: 5  # the teacher trains on every Nth frame; 600 demos: 404 steps an epoch at batch 16 (push: 290); 5 epochs took 32 min in session 7, 16:42 in session 8 (batch 32)
# conf/model/teacher.yaml's per-task settings (push and pick: region_context 2, scheduler none, query sentence):
teacher_region_context: 4   # 10 x 10 px per region: the towel from 0.120 to 0.605 (docs/results/session18-teacher/)
teacher_scheduler: cosine   # the last epoch settles: min 0.404 -> 0.272 but mean 0.697 -> 0.776 with context 4
teacher_query: content      # pick / push the white plate and the red bowl share a query (docs/results/session19-teacher/)
teacher_follow_weight: 1.0  # with the gate, queries stuck on the gripper follow the detector: min over two seeds 0.000 -> 0.375
teacher_follow_gate: unnamed  # (seed 1's dumbbell and blue ring), 0.460 -> 0.594 at seed 0 (docs/results/session20-teacher/)
teacher_follow_temperature: 1.0
teacher_mil_balance: true  # MIL weighs scenes with and without a word half each: the white objects found at seeds 1-5, not 3-4 before;
                           # over seeds 0-4 a tie on the bars (min 0.330 -> 0.362, p = 0.84; docs/results/session22-teacher/)
