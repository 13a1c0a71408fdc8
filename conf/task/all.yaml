name: all
commands: null
teacher_frame_subsample: 5  # the teacher trains on every Nth frame; 600 demos: every 5th frame keeps 5 epochs of the cpu scale within 15 min on 2 cores
