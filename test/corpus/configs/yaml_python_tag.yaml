# expect: yaml_python_tag.yaml | not valid YAML
name: !!python/object/apply:os.system ['touch /tmp/refmrac-pwned']
