# expect: config | must be a mapping
- name: fig1
