# expect: empty.yaml | is empty
