# expect: 'tick_period_s' expects a positive float
# at: 4:16
version: 1
tick_period_s: 0
root: success
