name: push
