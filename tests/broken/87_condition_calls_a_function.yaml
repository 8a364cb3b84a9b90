# expect: 'failure_if' of 'success': '__import__("os").system("true")': call is not part of the condition language
# at: 5:25
version: 1
root:
  success: {failure_if: '__import__("os").system("true")'}
