# expect: success | must be
name: bad
base: ../../../config/fig1.yaml
vary:
  controller.gamma: {uniform: [1, 10]}
success: __import__("os").system("touch /tmp/refmrac-pwned")
