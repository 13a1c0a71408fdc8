name: pick
commands: null
teacher_frame_subsample: 3  # the teacher trains on every Nth frame; 360 demos of ~54 steps: every 3rd frame
