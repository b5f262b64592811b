# No logger: metrics still reach the progress bar and summary.json
defaults:
  - schema
backend: none
video: false
