name: all
commands: null
teacher_frame_subsample: 5  # the teacher trains on every Nth frame; 600 demos: 404 steps an epoch at batch 16 (push: 290); 5 epochs took 32 min in session 7, 16:42 in session 8 (batch 32)
