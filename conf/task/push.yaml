name: push
# Narrow the run to some commands, e.g. task.commands="[push the blue box from left to right]"
commands: null
