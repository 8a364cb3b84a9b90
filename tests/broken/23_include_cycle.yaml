# expect: include cycle: 23_include_cycle.yaml -> cycle_partner.yaml -> 23_include_cycle.yaml
# at: 4:12
# also: includes/cycle_partner.yaml
version: 1
root:
  sequence:
    memory: true
    children:
      - include: includes/cycle_partner.yaml
