# expect: unacceptable character #x0007
# at: 5:8
# The body of this file is separated by U+2028, a YAML line break (not a \n).
version: 1 name: ab root: success
