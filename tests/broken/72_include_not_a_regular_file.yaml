# expect: cannot include '/dev/zero': not a regular file
# at: 4:17
version: 1
root: {include: /dev/zero}
