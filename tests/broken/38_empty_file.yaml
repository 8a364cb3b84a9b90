# expect: a tree file is a mapping with version, name, description, tick_period_s, scene, plugins, blackboard, subtrees, faults, root; got null
# at: 1:1
# This file holds nothing but comments.
