# expect: parameter 'policy' of 'parallel' must be one of 'success_on_all', 'success_on_one', 'success_on_selected', got 'success_on_some'
# at: 6:13
version: 1
root:
  parallel:
    policy: success_on_some
    children: [success, running]
