"""``bt-assembly view LOG``: a local web page that shows a recorded run tick by tick.

The tree with every node's status at the selected tick (collapsible subtrees, a node's
parameters, feedback and time spent RUNNING), a timeline to scrub and play with the run's
events as marks, the blackboard at that tick (changed keys highlighted, a filter) and the load
cell's force with a cursor at that tick: :mod:`.server` serves it from the installed package,
to this machine only; ``static/`` holds the page, plain HTML, CSS and JavaScript, nothing
fetched from elsewhere.
"""
