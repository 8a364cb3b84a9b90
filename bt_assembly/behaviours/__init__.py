"""Node families: one module each (composites, decorators, basic leaves, blackboard leaves)."""
