# expect: 'selected' is only used with policy 'success_on_selected'
# at: 6:5
version: 1
root:
  parallel:
    selected: [0]
    children: [success, success]
