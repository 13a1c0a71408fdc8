name: all
commands: null
teacher_frame_subsample: 5  # the teacher trains on every Nth frame; 600 demos: 202 steps an epoch (push: 145); 5 epochs took 32 min in session 7
