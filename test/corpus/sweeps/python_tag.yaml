# expect: python_tag.yaml | is not valid YAML
name: bad
base: ../../../config/fig1.yaml
vary:
  controller.gamma: !!python/object/apply:os.system ["touch /tmp/refmrac-pwned"]
success: max_abs_e_last_window <= 1e-3
