# python eval.py ckpt=PATH [disturbance=visual] [factors=all] [episodes=N] [workers=W]
# python eval.py policy=expert|blind_expert|random   (the ceiling and the floors, same runner and seeds)
# python eval.py -m ckpt=a.ckpt,b.ckpt          then: python -m tfa_lightning.report.tables multirun/eval
defaults:
  - scale: cpu
  - sim: default
  - disturbance: none
  - task: null       # push | pick | all (conf/task); default: the checkpoint's task (push for expert/random)
  - _self_

ckpt: null           # a policy checkpoint (train.py writes them under <run>/checkpoints/)
policy: null         # instead of ckpt: expert | blind_expert (knows all but the command) | random
random_mode: uniform # random policy: uniform joint targets, or "walk" around home
action: null         # checkpoint policy: how the action is read from the MDN: mode (the most probable component's
                     # mean) | peak (the component mean of highest mixture density) | sample (a draw); null: as trained
ee_floor: null       # m: a trained policy's joint targets kept with the grasp point at least this high above the table
                     # (sim/guard.py; beyond the paper; session 33). The expert pushes at 1.7-2.1 cm, grasps at 1.1-3 cm
episodes: ${scale.eval_episodes}   # per command
start_seed: 0        # evaluation seeds eval_seed(start_seed, command, episode, seed_range), never training seeds
seed_range: test     # test: reported numbers; val: tuning (the range train.py's rollout checks choose on)
factors: []          # held-out scene factors, one protocol each: light | table | camera | distractors, or all (sim/factors.py)
workers: 2
n_videos: 2          # episodes per protocol kept as mp4 (and, disturbed, for the gorilla figure and, with a teacher,
                     # reconstructions_<protocol>.json: m' placement and x' PSNR on those closed-loop episodes)
teacher: auto        # the gorilla figure's row m (the teacher's masked frames): auto = the teacher of the
                     # checkpoint's run (<run>/summary.json, models with masks), a teacher checkpoint, or null
out: null            # default: the Hydra run folder

hydra:
  run:
    dir: outputs/eval/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/eval/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
