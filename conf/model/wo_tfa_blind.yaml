# w/o TFA, command-blind (issue 9's learned floor): E and G get the empty bag of words instead of
# the command (conf/model/_policy_base.yaml, `blind`); trained and evaluated like wo_tfa.
defaults:
  - wo_tfa
  - _self_
name: wo_tfa_blind
blind: true
