# expect: cannot include '/dev/zero': it is outside
# at: 4:17
version: 1
root: {include: /dev/zero}
