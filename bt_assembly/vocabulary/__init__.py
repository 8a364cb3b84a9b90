"""The declaration vocabulary: what a node type, a plugin factory or a fault type declares.

- :mod:`.params`: :class:`~.params.Param` and :class:`~.params.Key`, typed parameter and
  blackboard-key declarations, and the blackboard references (``"{key}"``) in tree files;
- :mod:`.catalogue`: :class:`~.catalogue.NodeType`, :class:`~.catalogue.NodeKind`, the
  :class:`~.catalogue.Catalogue` of registered node types and the build request a composite
  factory receives.

The bottom of the layers (with :mod:`bt_assembly.errors`, :mod:`bt_assembly.context` and
:mod:`bt_assembly.protocols`): the registry (:mod:`bt_assembly.plugins`) holds these
declarations and the tree processing (:mod:`bt_assembly.tree`) reads them, so nothing here
imports either.
"""
