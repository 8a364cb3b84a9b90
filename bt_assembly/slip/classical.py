"""Classical slip detectors (the paper's linear SVM and random forest, Table II) on force windows.

Both classify one window (20 samples, turned into one of the paper's four input features by
:func:`bt_assembly.slip.windows.features`) and are trained with class-balanced weights, as the
neural detectors are (slip windows are the minority in grasp data):

- ``svm`` (:class:`SvmDetector`): scikit-learn's :class:`~sklearn.svm.LinearSVC` (L2 penalty,
  squared hinge, solved in the primal by liblinear: deterministic and fast for many more
  windows than features) on features standardized per column with training-set statistics.
  A linear SVM has no probabilities, so its decision value f is mapped through Platt's sigmoid
  ``p = 1 / (1 + exp(-(a * f + b)))``, with a and b fitted by a class-balanced logistic
  regression on out-of-fold decision values (3-fold stratified cross-validation, seeded; the
  in-sample values when a class has fewer than 3 windows). Balanced calibration puts p = 0.5
  at the balanced operating point, as the neural detectors' ``pos_weight`` does; a sigmoid of
  the decision function was chosen over ``LogisticRegression`` or ``SGDClassifier`` because
  the paper names a linear SVM, and liblinear's primal solver is exact and seed-independent.
- ``random_forest`` (:class:`RandomForestDetector`): scikit-learn's
  :class:`~sklearn.ensemble.RandomForestClassifier` (50 trees of depth at most 12 by default,
  seeded, ``n_jobs=1``) on the raw feature (trees need no scaling).

Weights never go through pickle or joblib:

- the SVM is a JSON file (:func:`~bt_assembly.slip.detector.write_weights`, format
  ``bt-assembly-slip-svm/1``): feature, column means and scales, coefficients, intercept and
  the sigmoid's a and b; floats round-trip exactly, so a loaded SVM predicts bit-identically.
- the forest is an ``.npz`` (:func:`numpy.savez_compressed`, read back with
  ``allow_pickle=False``) of every tree's arrays concatenated: ``children_left``,
  ``children_right`` (tree-local node ids, -1 at leaves, as scikit-learn stores them),
  ``feature``, ``threshold``, ``value`` (per-node class probabilities, shape (n_nodes, 2)) and
  ``node_offsets`` (where each tree starts, length n_trees + 1), plus ``header``, a 0-d unicode
  array holding JSON (format ``bt-assembly-slip-rf/1``, window size, threshold, feature, ...).

The forest always predicts with a vectorized numpy traversal of those arrays (after ``fit``
too, so a fitted and a loaded forest share one code path): all trees and windows step down one
level at a time, leaves pointing at themselves. As scikit-learn does, features are cast to
float32 before they are compared with the (float64) split thresholds, so the traversal picks
the same leaves and matches ``RandomForestClassifier.predict_proba`` to rounding (~1e-16).

Size: two detectors and their weights readers in one module: both train on the same prepared
features, and each reader checks every number it loads (the forest node by node).
"""

from __future__ import annotations

import json
import zipfile
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

from ..files import MAX_TENSOR_WEIGHTS_BYTES
from .detector import (
    DEFAULT_THRESHOLD,
    MAX_INPUT_SCALE,
    MAX_WEIGHT_MAGNITUDE,
    MIN_INPUT_SCALE,
    TRAINED_DETECTOR_PARAMS,
    WeightsError,
    WindowDetector,
    check_archive,
    check_array,
    check_feature,
    check_header,
    check_integer,
    check_number,
    check_windows,
    error_reason,
    json_weights,
    parse_json,
    read_weights,
    read_weights_bytes,
    resolve_weights,
    write_weights,
)
from .windows import feature_length, features

#: Folds of the cross-validation that produces the SVM's calibration data.
CALIBRATION_FOLDS = 3
#: The most trees a forest (trained or loaded) may have: the traversal holds a node index per
#: tree and window (50 by default).
MAX_FOREST_TREES = 1000
#: The most nodes of all trees together in a forest weights file (the shipped ones: 66,872 and
#: 85,820; 50 trees of depth 12 have at most 409,550).
MAX_FOREST_NODES = 4_000_000
#: The deepest tree a forest may have (the traversal steps once per level; 12 by default).
MAX_TREE_DEPTH = 128
#: The largest ``header`` (a JSON string) of a forest weights file, in characters.
MAX_FOREST_HEADER_CHARS = 64 * 1024
#: Windows traversed at once by the forest (bounds the (trees, windows) node-index array).
_CHUNK = 8192


def _training_set(windows: np.ndarray, labels: np.ndarray, window_size: int,
                  feature: str) -> tuple[np.ndarray, np.ndarray]:
    """Features of ``windows`` and 0/1 integer labels, or a clear ValueError."""
    x = features(check_windows(windows, window_size), feature)
    y = np.asarray(labels)
    if y.ndim != 1 or len(y) != len(x):
        raise ValueError(f"{len(x)} windows but labels of shape {y.shape}")
    if not np.isin(y, (0, 1)).all():
        raise ValueError("labels must be 0 (no slip) or 1 (slip)")
    y = y.astype(np.int64)
    if y.min() == y.max():
        raise ValueError("training needs both slip (1) and no-slip (0) windows")
    return x, y


def _sigmoid(t: np.ndarray) -> np.ndarray:
    """The logistic function without overflow for large |t|."""
    return 0.5 * (1.0 + np.tanh(0.5 * t))


class SvmDetector(WindowDetector):
    """A linear-SVM slip detector with a sigmoid-calibrated probability (plugin ``svm``).

    Args:
        feature: the input feature (``force``, ``normalized_force``, ``gradient``,
            ``normalized_gradient``).
        window_size: samples per window.
        threshold: flag probability (None: the weights file's, else 0.5).
        c: the SVM's inverse regularization strength (scikit-learn's ``C``).
        max_iter: liblinear's iteration limit.
        seed: seed of the calibration folds.
        weights: a weights file (JSON) to load instead of training.
    """

    FORMAT = "bt-assembly-slip-svm/1"
    PARAMS = TRAINED_DETECTOR_PARAMS

    def __init__(self, feature: str = "force", window_size: int = 20,
                 threshold: float | None = None, c: float = 1.0, max_iter: int = 5000,
                 seed: int = 0, weights: str | None = None):
        check_feature(feature)
        if not c > 0:
            raise ValueError(f"c must be > 0, got {c}")
        super().__init__(window_size,
                         DEFAULT_THRESHOLD if threshold is None else threshold)
        self.feature = feature
        self.c = float(c)
        self.max_iter = int(max_iter)
        self.seed = int(seed)
        self.mean: np.ndarray | None = None
        self.scale: np.ndarray | None = None
        self.coef: np.ndarray | None = None
        self.intercept = 0.0
        self.calibration = (1.0, 0.0)
        self.trained = False
        weights = resolve_weights(weights, "svm", ".json")
        if weights is not None:
            self._restore(read_weights(weights, self.FORMAT), weights)
            if threshold is not None:  # else the file's own
                self.threshold = threshold

    # -- training ----------------------------------------------------------------------

    def _svm(self) -> Any:
        from sklearn.svm import LinearSVC

        return LinearSVC(C=self.c, loss="squared_hinge", dual=False, class_weight="balanced",
                         max_iter=self.max_iter, random_state=self.seed)

    def fit(self, windows: np.ndarray, labels: np.ndarray) -> None:
        """Train on windows (n, window_size) and 0/1 labels (n,), deterministically."""
        from sklearn.linear_model import LogisticRegression
        from sklearn.model_selection import StratifiedKFold, cross_val_predict

        x, y = _training_set(windows, labels, self.window_size, self.feature)
        mean = x.mean(axis=0)
        scale = x.std(axis=0)
        # a (nearly) constant column (e.g. a flat normalized window): a weights file may not
        # hold a scale under MIN_INPUT_SCALE
        scale[scale < MIN_INPUT_SCALE] = 1.0
        z = (x - mean) / scale
        svm = self._svm().fit(z, y)
        if np.bincount(y).min() >= CALIBRATION_FOLDS:
            folds = StratifiedKFold(CALIBRATION_FOLDS, shuffle=True, random_state=self.seed)
            decision = cross_val_predict(self._svm(), z, y, cv=folds, method="decision_function")
        else:
            decision = svm.decision_function(z)
        platt = LogisticRegression(C=1e4, class_weight="balanced", max_iter=1000)
        platt.fit(decision[:, None], y)
        self.mean, self.scale = mean, scale
        self.coef = svm.coef_[0].astype(float)
        self.intercept = float(svm.intercept_[0])
        self.calibration = (float(platt.coef_[0, 0]), float(platt.intercept_[0]))
        self.trained = True

    def decision_function(self, windows: np.ndarray) -> np.ndarray:
        """The SVM's signed decision value of each window (positive: the slip side)."""
        if not self.trained:
            raise RuntimeError("the svm detector is not trained (no weights)")
        x = features(check_windows(windows, self.window_size), self.feature)
        return ((x - self.mean) / self.scale) @ self.coef + self.intercept

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:
        a, b = self.calibration
        return _sigmoid(a * self.decision_function(windows) + b)

    # -- weights -------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        if not self.trained:
            raise RuntimeError("cannot save an untrained detector")
        write_weights(path, {
            **self.header(), "feature": self.feature, "c": self.c,
            "mean": self.mean.tolist(), "scale": self.scale.tolist(),
            "coef": self.coef.tolist(), "intercept": self.intercept,
            "calibration": {"a": self.calibration[0], "b": self.calibration[1]},
        })

    @classmethod
    def load(cls, path: str | Path) -> SvmDetector:
        payload = read_weights(path, cls.FORMAT)
        detector = SvmDetector()
        detector._restore(payload, path)
        return detector

    def _restore(self, payload: dict[str, Any], path: str | Path) -> None:
        """Take the checked values of a weights file: the header, ``mean``, ``scale`` and
        ``coef`` lists of the feature's length (finite; the scales in [:data:`MIN_INPUT_SCALE`,
        :data:`MAX_INPUT_SCALE`], the rest within :data:`MAX_WEIGHT_MAGNITUDE`, as the
        intercept and the calibration are), ``c`` > 0."""
        try:
            feature = payload["feature"]
            if not isinstance(feature, str):
                raise ValueError(f"feature must be a string, got {type(feature).__name__}")
            check_feature(feature)
            window_size, threshold = check_header(payload)
            length = feature_length(feature, window_size)
            arrays = []
            for name in ("mean", "scale", "coef"):
                values = payload[name]
                if not isinstance(values, list):
                    raise ValueError(f"{name} must be a list of numbers")
                if len(values) != length:
                    raise ValueError(f"{name} has shape ({len(values)},), expected ({length},)")
                if not all(isinstance(v, int | float) and not isinstance(v, bool)
                           for v in values):
                    raise ValueError(f"{name} must hold numbers only")
                arrays.append(np.array(values, dtype=float))
            check_array(arrays[0], "mean", (length,))
            check_array(arrays[1], "scale", (length,), magnitude=MAX_INPUT_SCALE,
                        low=MIN_INPUT_SCALE)
            check_array(arrays[2], "coef", (length,))
            intercept = check_number(payload["intercept"], "intercept", -MAX_WEIGHT_MAGNITUDE,
                                     MAX_WEIGHT_MAGNITUDE)
            calibration = payload["calibration"]
            if not isinstance(calibration, dict):
                raise ValueError("calibration must be a mapping of a and b")
            a, b = (check_number(calibration[k], f"calibration {k}", -MAX_WEIGHT_MAGNITUDE,
                                 MAX_WEIGHT_MAGNITUDE) for k in ("a", "b"))
            c = check_number(payload.get("c", 1.0), "c", 0.0, open_low=True)
            WindowDetector.__init__(self, window_size, threshold)
        except KeyError as error:
            raise WeightsError(f"{path}: malformed svm weights: missing {error}") from None
        except (TypeError, ValueError) as error:
            raise WeightsError(f"{path}: malformed svm weights: {error}") from None
        self.feature, self.c = feature, c
        self.mean, self.scale, self.coef = arrays
        self.intercept, self.calibration = intercept, (a, b)
        self.trained = True


class RandomForestDetector(WindowDetector):
    """A random-forest slip detector predicting by numpy tree traversal (plugin
    ``random_forest``).

    Args:
        feature: the input feature (``force``, ``normalized_force``, ``gradient``,
            ``normalized_gradient``).
        window_size: samples per window.
        threshold: flag probability (None: the weights file's, else 0.5).
        n_estimators: trees in the forest.
        max_depth: the trees' depth limit.
        min_samples_leaf: fewest training windows in a leaf.
        seed: the forest's seed (bootstrap samples and split features).
        weights: a weights file (``.npz``) to load instead of training.

    Attributes:
        forest: the fitted scikit-learn forest after :meth:`fit` (None after loading; it is
            kept for inspection only: predictions use the exported arrays).
    """

    FORMAT = "bt-assembly-slip-rf/1"
    PARAMS = TRAINED_DETECTOR_PARAMS

    def __init__(self, feature: str = "force", window_size: int = 20,
                 threshold: float | None = None, n_estimators: int = 50, max_depth: int = 12,
                 min_samples_leaf: int = 1, seed: int = 0, weights: str | None = None):
        check_feature(feature)
        for name, value in (("n_estimators", n_estimators), ("max_depth", max_depth),
                            ("min_samples_leaf", min_samples_leaf)):
            if not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if n_estimators > MAX_FOREST_TREES or max_depth > MAX_TREE_DEPTH:
            raise ValueError(f"at most {MAX_FOREST_TREES} trees of depth {MAX_TREE_DEPTH}, got "
                             f"{n_estimators} of depth {max_depth}")
        super().__init__(window_size,
                         DEFAULT_THRESHOLD if threshold is None else threshold)
        self.feature = feature
        self.n_estimators = int(n_estimators)
        self.max_depth = int(max_depth)
        self.min_samples_leaf = int(min_samples_leaf)
        self.seed = int(seed)
        self.forest: Any = None
        self.trees: dict[str, np.ndarray] | None = None
        self.trained = False
        weights = resolve_weights(weights, "random_forest", ".npz")
        if weights is not None:
            self._restore(*_read_npz(weights, self.FORMAT), weights)
            if threshold is not None:  # else the file's own
                self.threshold = threshold

    # -- training ----------------------------------------------------------------------

    def fit(self, windows: np.ndarray, labels: np.ndarray) -> None:
        """Train on windows (n, window_size) and 0/1 labels (n,), deterministically."""
        from sklearn.ensemble import RandomForestClassifier

        x, y = _training_set(windows, labels, self.window_size, self.feature)
        forest = RandomForestClassifier(
            n_estimators=self.n_estimators, max_depth=self.max_depth,
            min_samples_leaf=self.min_samples_leaf, class_weight="balanced",
            random_state=self.seed, n_jobs=1)
        forest.fit(x, y)
        self._pack(_export(forest), "the fitted forest")
        self.forest = forest
        self.trained = True

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:
        if not self.trained:
            raise RuntimeError("the random-forest detector is not trained (no weights)")
        x = features(check_windows(windows, self.window_size), self.feature)
        # scikit-learn compares float32 features with float64 thresholds: do the same
        x = np.asarray(x, dtype=np.float32)
        if len(x) <= _CHUNK:
            return self._traverse(x)
        return np.concatenate([self._traverse(x[k:k + _CHUNK])
                               for k in range(0, len(x), _CHUNK)])

    def _traverse(self, x: np.ndarray) -> np.ndarray:
        n, d = x.shape
        flat = x.ravel()
        offset = np.arange(n) * d
        node = np.repeat(self._roots[:, None], n, axis=1)  # (trees, windows)
        for _ in range(self._depth):
            left = flat[self._feature[node] + offset] <= self._threshold[node]
            node = np.where(left, self._left[node], self._right[node])
        return self._slip[node].sum(axis=0) / len(self._roots)

    # -- weights -------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        if not self.trained:
            raise RuntimeError("cannot save an untrained detector")
        header = {**self.header(), "feature": self.feature, "classes": [0, 1],
                  "n_estimators": len(self._roots), "max_depth": self.max_depth,
                  "min_samples_leaf": self.min_samples_leaf, "seed": self.seed}
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_name(path.name + ".tmp")
        with temporary.open("wb") as file:  # a file object: numpy appends no ".npz"
            np.savez_compressed(file, header=np.array(json.dumps(header)), **self.trees)
        temporary.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> RandomForestDetector:
        header, arrays = _read_npz(path, cls.FORMAT)
        detector = RandomForestDetector()
        detector._restore(header, arrays, path)
        return detector

    def _restore(self, header: dict[str, Any], arrays: dict[str, np.ndarray],
                 path: str | Path) -> None:
        try:
            feature = header["feature"]
            if not isinstance(feature, str):
                raise ValueError(f"feature must be a string, got {type(feature).__name__}")
            check_feature(feature)
            window_size, threshold = check_header(header)
            if header.get("classes", [0, 1]) != [0, 1]:
                raise ValueError(f"classes {str(header.get('classes'))[:40]}, expected [0, 1]")
            max_depth = check_integer(header.get("max_depth", self.max_depth), "max_depth", 1,
                                      MAX_TREE_DEPTH)
            min_samples_leaf = check_integer(header.get("min_samples_leaf",
                                                        self.min_samples_leaf),
                                             "min_samples_leaf", 1, 2 ** 62)
            seed = check_integer(header.get("seed", self.seed), "seed", -2 ** 62, 2 ** 62)
            WindowDetector.__init__(self, window_size, threshold)
        except KeyError as error:
            raise WeightsError(f"{path}: malformed random-forest weights: missing {error}"
                               ) from None
        except (TypeError, ValueError) as error:
            raise WeightsError(f"{path}: malformed random-forest weights: {error}") from None
        self.feature = feature
        self.max_depth, self.min_samples_leaf, self.seed = max_depth, min_samples_leaf, seed
        self._pack(arrays, path)
        self.n_estimators = len(self._roots)
        self.forest = None
        self.trained = True

    def _pack(self, arrays: dict[str, np.ndarray], source: str | Path) -> None:
        """Check the exported tree arrays and build the traversal's global-index arrays."""
        try:
            packed = _pack(arrays, feature_length(self.feature, self.window_size))
        except (KeyError, TypeError, ValueError, IndexError) as error:
            raise WeightsError(f"{source}: malformed random-forest weights: {error}") from None
        self.trees = {k: arrays[k] for k in _ARRAYS}
        (self._roots, self._left, self._right, self._feature, self._threshold, self._slip,
         self._depth) = packed


#: The arrays of a forest weights file besides its header.
_ARRAYS = ("children_left", "children_right", "feature", "threshold", "value", "node_offsets")


def _export(forest: Any) -> dict[str, np.ndarray]:
    """Every tree's arrays, concatenated, with values normalized to class probabilities."""
    trees = [estimator.tree_ for estimator in forest.estimators_]
    value = np.concatenate([tree.value[:, 0, :] for tree in trees])
    normalizer = value.sum(axis=1, keepdims=True)
    normalizer[normalizer == 0.0] = 1.0  # as DecisionTreeClassifier.predict_proba does
    return {
        "children_left": np.concatenate([tree.children_left for tree in trees]).astype(np.int64),
        "children_right": np.concatenate([tree.children_right for tree in trees]
                                         ).astype(np.int64),
        "feature": np.concatenate([tree.feature for tree in trees]).astype(np.int64),
        "threshold": np.concatenate([tree.threshold for tree in trees]).astype(np.float64),
        "value": value / normalizer,
        "node_offsets": np.cumsum([0] + [tree.node_count for tree in trees]).astype(np.int64),
    }


def _pack(arrays: dict[str, np.ndarray], n_features: int) -> tuple[Any, ...]:
    """Validate tree arrays and return (roots, left, right, feature, threshold, p_slip, depth)
    in global node ids, leaves pointing at themselves (threshold +inf: always "left").

    Every index is checked before it is used: a child inside its own tree and after its
    parent (no cycle), a split feature inside the window's feature, at most
    :data:`MAX_FOREST_TREES` trees, :data:`MAX_FOREST_NODES` nodes and depth
    :data:`MAX_TREE_DEPTH`; thresholds finite; leaf probabilities in [0, 1]. A forest that
    passes predicts probabilities in [0, 1] and never indexes out of range.
    """
    left = np.asarray(arrays["children_left"])
    right = np.asarray(arrays["children_right"])
    feature = np.asarray(arrays["feature"])
    threshold = np.asarray(arrays["threshold"])
    value = np.asarray(arrays["value"])
    offsets = np.asarray(arrays["node_offsets"])
    for name, array in (("children_left", left), ("children_right", right),
                        ("feature", feature), ("node_offsets", offsets)):
        if array.dtype.kind not in "iu" or array.ndim != 1:
            raise ValueError(f"{name} must be a 1-D integer array")
    if threshold.dtype.kind != "f" or value.dtype.kind != "f":
        raise ValueError("threshold and value must be float arrays")
    n = len(left)
    if n > MAX_FOREST_NODES:
        raise ValueError(f"{n} nodes, beyond the limit of {MAX_FOREST_NODES}")
    if not 2 <= len(offsets) <= MAX_FOREST_TREES + 1:
        raise ValueError(f"node_offsets must hold 2 to {MAX_FOREST_TREES + 1} entries (1 to "
                         f"{MAX_FOREST_TREES} trees), got {len(offsets)}")
    if not (len(right) == len(feature) == len(threshold) == n and value.shape == (n, 2)):
        raise ValueError("tree arrays of inconsistent shapes")
    for name, array in (("children_left", left), ("children_right", right),
                        ("feature", feature), ("node_offsets", offsets)):
        if n and (int(array.min()) < -2 or int(array.max()) > n):
            raise ValueError(f"{name} holds indices outside [-2, {n}]")
    # in range: safe to compute with as int64 (an unsigned array would turn float with int64)
    left, right, feature, offsets = (array.astype(np.int64)
                                     for array in (left, right, feature, offsets))
    if offsets[0] != 0 or offsets[-1] != n or (np.diff(offsets) < 1).any():
        raise ValueError("node_offsets must rise from 0 to the node count")
    tree_start = np.repeat(offsets[:-1], np.diff(offsets))
    tree_end = np.repeat(offsets[1:], np.diff(offsets))
    index = np.arange(n)
    leaf = left == -1
    if (right[leaf] != -1).any():
        raise ValueError("a leaf with a right child")
    gl = np.where(leaf, index, left + tree_start)
    gr = np.where(leaf, index, right + tree_start)
    internal = ~leaf
    # scikit-learn numbers children after their parent: this also rules out cycles
    for child in (gl, gr):
        if ((child[internal] <= index[internal]) | (child[internal] >= tree_end[internal])).any():
            raise ValueError("a child outside its tree or before its parent")
    if ((feature[internal] < 0) | (feature[internal] >= n_features)).any():
        raise ValueError(f"split features must be in [0, {n_features})")
    if not np.isfinite(threshold[internal]).all():
        raise ValueError("non-finite split thresholds")
    if not np.isfinite(value).all() or (value < 0).any() or (value > 1).any():
        raise ValueError("class probabilities must be in [0, 1]")
    depth, frontier = 0, offsets[:-1]
    while True:
        frontier = frontier[internal[frontier]]
        if not len(frontier):
            break
        if depth == MAX_TREE_DEPTH:
            raise ValueError(f"a tree deeper than the limit of {MAX_TREE_DEPTH}")
        frontier = np.unique(np.concatenate((gl[frontier], gr[frontier])))
        depth += 1
    return (offsets[:-1].astype(np.intp), gl.astype(np.intp), gr.astype(np.intp),
            np.where(leaf, 0, feature).astype(np.intp),
            np.where(leaf, np.inf, threshold.astype(np.float64)),
            np.ascontiguousarray(value[:, 1], dtype=np.float64), depth)


#: The largest number of elements of each array of a forest weights file (checked in the
#: arrays' headers, before any is read).
_MAX_ELEMENTS = {"header": 1, "value": 2 * MAX_FOREST_NODES,
                 "node_offsets": MAX_FOREST_TREES + 1}


def _check_npz(data: bytes) -> None:
    """Check an .npz archive before numpy reads it: the archive's limits
    (:func:`~bt_assembly.slip.detector.check_archive`) and every ``.npy`` member's header: a
    plain (non-object) dtype, a shape within :data:`_MAX_ELEMENTS` (else
    :data:`MAX_FOREST_NODES`) and no more bytes than the member holds, so numpy allocates
    nothing a header merely claims.

    Raises:
        ValueError: the first problem found.
    """
    check_archive(data, MAX_TENSOR_WEIGHTS_BYTES)
    with zipfile.ZipFile(BytesIO(data)) as archive:
        for member in archive.infolist():
            if not member.filename.endswith(".npy"):
                continue  # numpy reads none but .npy members as arrays (and never unpickles)
            name = member.filename.removesuffix(".npy")
            with archive.open(member) as stream:
                version = np.lib.format.read_magic(stream)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(stream)
                elif version == (2, 0):
                    shape, _, dtype = np.lib.format.read_array_header_2_0(stream)
                else:
                    raise ValueError(f"array {name[:40]!r} of unsupported .npy version "
                                     f"{version}")
            if dtype.hasobject:
                raise ValueError(f"array {name[:40]!r} holds Python objects")
            count = int(np.prod(shape, dtype=object))
            limit = _MAX_ELEMENTS.get(name, MAX_FOREST_NODES)
            if count > limit:
                raise ValueError(f"array {name[:40]!r} of {count} elements, beyond the limit "
                                 f"of {limit}")
            if count * dtype.itemsize > member.file_size:
                raise ValueError(f"array {name[:40]!r} declares more data than it holds")


def _read_npz(path: str | Path, expected: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The JSON header and tree arrays of a forest weights file, loaded without pickle.

    The file is read whole first (a regular file of at most
    :data:`~bt_assembly.files.MAX_TENSOR_WEIGHTS_BYTES`) and its archive checked
    (:func:`_check_npz`) before numpy parses it.

    Raises:
        WeightsError: missing, not a regular file, too large, not an npz (a pickle, another
            detector's JSON or torch file), an object array anywhere, an array beyond its
            limit, or a header of another format.
    """
    data = read_weights_bytes(path, MAX_TENSOR_WEIGHTS_BYTES)
    if data[:4] != b"PK\x03\x04":  # not a zip: JSON weights of another detector, a pickle, ...
        json_weights(data, path, expected)  # raises the base's one-line reason
        raise WeightsError(f"{path}: {expected} weights must be an .npz file, found JSON")
    try:
        _check_npz(data)
        with np.load(BytesIO(data), allow_pickle=False) as npz:
            if "header" not in npz.files:
                raise WeightsError(f"{path}: not a bt-assembly weights file (an archive with "
                                   f"no header; expected {expected})")
            raw = npz["header"]
            if raw.dtype.kind != "U" or raw.ndim != 0:
                raise WeightsError(f"{path}: the header is not a JSON string")
            if len(str(raw)) > MAX_FOREST_HEADER_CHARS:
                raise WeightsError(f"{path}: a header of more than {MAX_FOREST_HEADER_CHARS} "
                                   f"characters")
            header = parse_json(str(raw))
            if not isinstance(header, dict) or header.get("format") != expected:
                found = header.get("format") if isinstance(header, dict) else \
                    type(header).__name__
                raise WeightsError(f"{path}: weights of format {str(found)[:40]!r}, expected "
                                   f"{expected!r}")
            missing = [name for name in _ARRAYS if name not in npz.files]
            if missing:
                raise WeightsError(f"{path}: malformed random-forest weights: missing "
                                   f"{', '.join(missing)}")
            arrays = {name: npz[name] for name in _ARRAYS}
    except WeightsError:
        raise
    except Exception as error:  # numpy and zipfile raise many kinds of error on garbage
        raise WeightsError(f"{path}: not a safe bt-assembly weights file "
                           f"({error_reason(error)})") from None
    return header, arrays
