# expect: yaml_syntax_error.yaml | not valid YAML
name: fig1
rate: [100
