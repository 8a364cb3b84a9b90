# expect: unacceptable character #x0007
# at: 4:15
version: 1
name: assemblyline
root: success
