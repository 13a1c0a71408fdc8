# TFA, command-blind (issue 9's learned floor): E and G get the empty bag of words instead of the
# command (conf/model/_policy_base.yaml, `blind`); trained and evaluated like tfa.
defaults:
  - tfa
  - _self_
name: tfa_blind
blind: true
