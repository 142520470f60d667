"""A model's indexed constraints and named Expressions converted once per component, not once per
node: each component's rule is called with a placeholder for the node (Pyomo's IndexTemplate) in
place of the time index, the expression it returns is converted to CasADi as a function of the
leaves it reads at that node, and that function is mapped over the nodes (Function.map). Only the
leaves are looked up node by node, so a component costs about as much to convert at 200 nodes as
at 50.

The rule is taken for a component's datas only where that is exact:
- the component has a rule (not a constant) and its time index is one position of its index,
  whose values are points of the model's ContinuousSet(s);
- every data still holds the expression its rule made (`model.declaration.declared_expressions`,
  recorded by `build_model`, compared by identity; for a model whose snapshot is still the one
  `build_model` kept, only the component's presence in the record), so a data edited after
  building, or a model without that record, is converted by its own expression;
- the rule builds its expression from the placeholder without asking for its value (a Python
  test or dictionary lookup on the node raises, and the component is converted node by node);
- every named Expression it reads at the same node is templated too (so an edited Expression
  reaches all that read it), and any other index it reads is resolved per node.

The components that are templated are grouped by the nodes they are declared on (each group, a
`Layer`, is one CasADi Function of one node's leaves, mapped over its nodes); a layer may read
another's outputs, at any node. Everything else (scalar Expressions such as the objective's
integrals, the components that cannot be templated) is converted by the caller
(solving.compiled_route): node by node, but for a sum of templated Expressions, which is the sum
of their mapped outputs.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import pyomo.environ as pyo
import pyomo.core.expr as EXPR
from pyomo.core.expr.numvalue import native_numeric_types, native_types
from pyomo.core.expr.relational_expr import EqualityExpression, InequalityExpression, RangedExpression
from pyomo.core.expr.template_expr import GetItemExpression, IndexTemplate, resolve_template
from pyomo.dae import ContinuousSet


class NotTemplated(Exception):
    """A component (group) whose rule cannot stand for its datas: it is converted node by node."""


class Dropped(Exception):
    """A group found not templatable while its layer was converted (`gid`)."""

    def __init__(self, gid: tuple):
        super().__init__(gid)
        self.gid = gid


@dataclass
class Group:
    """The datas of one component that share every index but the node: `key` is the index with
    None at the node's position `position`; `datas` and `nodes` in node order."""

    component: Any
    key: tuple
    position: int
    datas: list
    nodes: tuple
    template: Any = None        # the rule's expression at the placeholder `index`
    index: IndexTemplate | None = None
    reads: dict = field(default_factory=dict)  # group ids of the named Expressions it reads, in order
    layer: "Layer | None" = None
    row: int = -1               # its output's row in its layer

    @property
    def gid(self) -> tuple:
        return id(self.component), self.key


@dataclass
class Layer:
    """The templated groups declared on the same nodes: one CasADi Function of a node's leaves
    (`slots`, one entry per node each) giving every group's output at that node."""

    nodes: tuple
    number: int = -1
    groups: list = field(default_factory=list)
    slots: list = field(default_factory=list)        # per slot: tuple of one source per node
    slot_of: dict = field(default_factory=dict)      # sources tuple -> slot
    symbols: list = field(default_factory=list)      # SX symbol per slot
    outputs: list = field(default_factory=list)      # SX per group
    function: Any = None

    def __post_init__(self):
        self.column = {t: k for k, t in enumerate(self.nodes)}  # node -> its column


def _time_points(m: pyo.ConcreteModel) -> set:
    return {t for s in m.component_objects(ContinuousSet, descend_into=True) for t in s}


def _time_position(keys: list[tuple], times: set) -> int | None:
    """The index position that runs over the nodes: of the positions whose values are all time
    points, the one with the most distinct values (another small index, 0 or 1, may be a node too)."""
    if not keys:
        return None
    best, count = None, 1
    for pos in range(len(keys[0])):
        values = set(k[pos] for k in keys)
        if len(values) > count and values <= times:
            best, count = pos, len(values)
    return best


def find_groups(m: pyo.ConcreteModel, unedited: bool = False) -> dict[tuple, Group]:
    """Every group of datas whose component's rule may stand for them (the module's conditions but
    the last two, which `template` checks), by group id. `unedited`: the model's snapshot is the
    one `build_model` kept (model.declaration.same_snapshot), so every recorded data still holds
    its recorded expression and only a component's presence in the record is checked."""
    record = getattr(m, "declared_expressions", None)
    times = _time_points(m)
    groups: dict[tuple, Group] = {}
    if not record or not times:
        return groups
    get = record.get
    for ctype in (pyo.Constraint, pyo.Expression):
        for comp in m.component_objects(ctype, active=True, descend_into=True):
            rule = getattr(comp, "_rule", None)
            if not comp.is_indexed() or rule is None or rule.constant():
                continue
            items = comp._data.items()
            if ctype is pyo.Constraint:
                items = [(k, d) for k, d in items if d.active]
            keys = [k for k, _ in items] if comp.dim() > 1 else [(k,) for k, _ in items]
            pos = _time_position(keys, times)
            if pos is None:
                continue
            # the record holds each data, so an id found there is that data's
            if unedited:
                first = next(iter(items))[1]
                if (r := get(id(first))) is None or r[0] is not first:
                    continue  # declared after the record (by a cost)
            elif not all((r := get(id(d))) is not None and r[1] is d.expr for _, d in items):
                continue  # edited after its rule made it
            by_key: dict[tuple, list] = {}
            for k, (_, d) in zip(keys, items):
                by_key.setdefault(k[:pos] + (None,) + k[pos + 1:], []).append((k[pos], d))
            for key, pairs in by_key.items():
                pairs.sort(key=_first)
                g = Group(comp, key, pos, [d for _, d in pairs], tuple(t for t, _ in pairs))
                groups[g.gid] = g
    return groups


def _first(pair: tuple):
    return pair[0]


def template(g: Group, groups: dict[tuple, Group]) -> None:
    """The group's rule called with a placeholder for the node (raises NotTemplated if the rule
    needs the node's value); records the named Expressions it reads at the same node."""
    T = IndexTemplate(g.component.index_set())
    index = g.key[:g.position] + (T,) + g.key[g.position + 1:]
    try:
        expr = g.component._rule(g.component.parent_block(), index if len(index) > 1 else index[0])
    except Exception as exc:  # any use of the node's value: a test, a lookup, a float()
        raise NotTemplated(f"{g.component.name}: {type(exc).__name__}") from exc
    if isinstance(expr, tuple):
        from pyomo.core.expr.relational_expr import tuple_to_relational_expr
        expr = tuple_to_relational_expr(expr)
    if g.component.ctype is pyo.Constraint and not isinstance(
            expr, (EqualityExpression, InequalityExpression, RangedExpression)):
        raise NotTemplated(f"{g.component.name}: not a relation")
    g.template, g.index = expr, T
    for node in _nodes(expr):
        if isinstance(node, GetItemExpression) and node.args[0].ctype is pyo.Expression:
            g.reads[_read_group(node, T, groups).gid] = None


def _nodes(expr):
    """Every node of a template expression once (it is one node's worth: small)."""
    seen, stack = set(), [expr]
    while stack:
        node = stack.pop()
        if type(node) in native_types or id(node) in seen:
            continue
        seen.add(id(node))
        yield node
        if node.is_expression_type():
            stack.extend(node.args if not node.is_named_expression_type() else (node.expr,))


def _read_group(node: GetItemExpression, T: IndexTemplate, groups: dict) -> Group:
    """The group of the named Expression `node` reads at the same node (else NotTemplated)."""
    comp, idx = node.args[0], node.args[1:]
    if sum(i is T for i in idx) == 1 and all(i is T or type(i) in native_types for i in idx):
        pos = next(k for k, i in enumerate(idx) if i is T)
        g = groups.get((id(comp), tuple(None if k == pos else i for k, i in enumerate(idx))))
        if g is not None and g.position == pos:
            return g
    raise NotTemplated(f"{comp.name} read at another node or not templated")


def without(groups: dict[tuple, Group], gid: tuple) -> dict[tuple, Group]:
    """`groups` less `gid` and every group that reads it (at any remove), reset for a new build."""
    out = {k: g for k, g in groups.items() if k != gid}
    changed = True
    while changed:
        changed = False
        for k in [k for k, g in out.items() if not g.reads.keys() <= out.keys()]:
            del out[k]
            changed = True
    for g in out.values():
        g.layer, g.row = None, -1
    return out


def select(groups: dict[tuple, Group]) -> dict[tuple, Group]:
    """The groups whose rule stands for them: templated, and reading only templated groups."""
    ok = {}
    for gid, g in groups.items():
        try:
            template(g, groups)
            ok[gid] = g
        except NotTemplated:
            pass
    return without(ok, None)  # a group reading one that is not templated is not either


# --- conversion ---------------------------------------------------------------------------------
#: a slot's source at one node: ("x", variable position), ("p", Param position), ("c", value) or
#: ("o", layer number, row, column): another layer's output
Source = tuple


class LayerConverter:
    """Template expressions -> SX in the layer's slot symbols, memoised on node identity."""

    def __init__(self, layer: Layer, number: int, position: dict[int, int], p_index: dict[int, int],
                 operation: Callable, layers_of: Callable[[Group], Layer]):
        self.layer, self.number = layer, number
        self.position, self.p_index = position, p_index
        self.operation, self.layers_of = operation, layers_of
        self.memo: dict[int, Any] = {}
        self.keep: list = []
        self.T: IndexTemplate | None = None
        self._leaves: dict[tuple, tuple] = {}

    def slot(self, sources: tuple) -> ca.SX:
        s = self.layer.slot_of.get(sources)
        if s is None:
            s = self.layer.slot_of[sources] = len(self.layer.slots)
            self.layer.slots.append(sources)
            self.layer.symbols.append(ca.SX.sym(f"s{s}"))
        return self.layer.symbols[s]

    def source(self, data) -> Source:
        """A leaf data's source: a variable, a mutable Param or a constant."""
        if type(data) in native_numeric_types:  # an immutable Param's value
            return ("c", float(data))
        if data.is_variable_type():
            return ("x", self.position[id(data)])
        if data.is_parameter_type() and id(data) in self.p_index:
            return ("p", self.p_index[id(data)])
        return ("c", float(pyo.value(data)))

    def group(self, g: Group) -> ca.SX:
        """The output of group g (of this layer): a constraint's body less its lower side for an
        equality (as solving.compiled_route's g), else its body; an Expression's value."""
        self.T = g.index
        e = g.template
        if g.component.ctype is pyo.Expression:
            return self(e)
        lb, body, _ = _bounded(e)
        out = self(body)
        return out - self(lb) if isinstance(e, EqualityExpression) else out

    def __call__(self, node):
        if type(node) in native_numeric_types:
            return float(node)
        hit = self.memo.get(id(node))
        if hit is not None:
            return hit
        out = self._convert(node)
        self.memo[id(node)] = out
        self.keep.append(node)
        return out

    def _convert(self, node):
        if isinstance(node, IndexTemplate):  # the node's own value as a number
            return self.slot(tuple(("c", float(t)) for t in self.layer.nodes))
        if isinstance(node, GetItemExpression):
            return self._getitem(node)
        if node.is_expression_type():
            if node.is_named_expression_type():
                return self(node.expr)  # a data named outright: its own (current) expression
            return self.operation(node)([self(a) for a in node.args])
        if node.is_variable_type() or node.is_parameter_type():
            src = self.source(node)
            return src[1] if src[0] == "c" else self.slot((src,) * len(self.layer.nodes))
        return float(pyo.value(node))

    def _getitem(self, node: GetItemExpression):
        comp, idx = node.args[0], node.args[1:]
        if comp.ctype is pyo.Expression:
            g = _read_group(node, self.T, self._groups)
            if g.layer is self.layer:  # the same node's output of this layer
                return self._outputs[g.row]
            other = self.layers_of(g)
            col = other.column
            try:
                return self.slot(tuple(("o", other.number, g.row, col[t]) for t in self.layer.nodes))
            except KeyError as exc:
                raise NotTemplated(f"{comp.name} is not declared at every node") from exc
        # the same leaf read by many templates is looked up once
        pattern = (id(comp), tuple(("T",) if i is self.T else i if type(i) in native_types else id(i)
                                   for i in idx))
        sources = self._leaves.get(pattern)
        if sources is None:
            sources = self._leaves[pattern] = tuple(self.source(d) for d in self._datas(comp, idx))
        if all(s[0] == "c" for s in sources) and len({s[1] for s in sources}) == 1:
            return sources[0][1]
        return self.slot(sources)

    def _datas(self, comp, idx) -> list:
        """The data `comp[idx]` at each of the layer's nodes."""
        T, data = self.T, comp._data
        if all(i is T or type(i) in native_types for i in idx):  # the common case: no lookup
            keys = [tuple(t if i is T else i for i in idx) for t in self.layer.nodes]
        else:
            keys = []
            for t in self.layer.nodes:
                T.set_value(t)
                try:
                    keys.append(tuple(_index_value(i) for i in idx))
                except (KeyError, ValueError, TypeError) as exc:
                    raise NotTemplated(f"{comp.name}: {exc}") from exc
                finally:
                    T.set_value()
        if len(idx) == 1:
            keys = [k[0] for k in keys]
        try:
            return [data[k] if k in data else comp[k] for k in keys]
        except (KeyError, ValueError, TypeError) as exc:
            raise NotTemplated(f"{comp.name}: {exc}") from exc


def _index_value(i):
    """An index of a template at the placeholder's current value."""
    if type(i) in native_types:
        return i
    if isinstance(i, IndexTemplate):
        return i()
    if isinstance(i, GetItemExpression) and all(isinstance(a, IndexTemplate) or type(a) in native_types
                                                for a in i.args[1:]):  # a Param read at the node
        index = tuple(_index_value(a) for a in i.args[1:])
        return pyo.value(i.args[0][index if len(index) > 1 else index[0]])
    return pyo.value(resolve_template(i))


def _bounded(expr):
    """(lower, body, upper) as Pyomo's ConstraintData.to_bounded_expression makes them."""
    if isinstance(expr, RangedExpression):
        return expr.args
    lhs, rhs = expr.args
    eq = isinstance(expr, EqualityExpression)
    if type(rhs) in native_types or not rhs.is_potentially_variable():
        return (rhs if eq else None), lhs, rhs
    if type(lhs) in native_types or not lhs.is_potentially_variable():
        return lhs, rhs, (lhs if eq else None)
    return (0 if eq else None), lhs - rhs, 0


def build_layers(groups: dict[tuple, Group], position: dict[int, int], p_index: dict[int, int],
                 operation: Callable) -> list[Layer]:
    """The templated groups as layers in an order where each reads only earlier ones (groups of a
    layer that would read a later one are dropped, with what reads them: NotTemplated)."""
    by_nodes: dict[tuple, Layer] = {}
    for g in groups.values():
        layer = by_nodes.setdefault(g.nodes, Layer(g.nodes))
        g.layer, g.row = layer, len(layer.groups)
        layer.groups.append(g)
    order: list[Layer] = []
    state: dict[int, str] = {}

    def visit(layer: Layer):
        if state.get(id(layer)) == "done":
            return
        state[id(layer)] = "open"
        for g in layer.groups:
            for r in g.reads:
                if groups[r].layer is not layer:
                    if state.get(id(groups[r].layer)) == "open":
                        raise Dropped(g.gid)  # layers that read each other
                    visit(groups[r].layer)
        state[id(layer)] = "done"
        layer.number = len(order)
        order.append(layer)

    for layer in by_nodes.values():
        visit(layer)
    for layer in order:
        conv = LayerConverter(layer, layer.number, position, p_index, operation, lambda g: g.layer)
        layer.outputs = [None] * len(layer.groups)
        conv._groups, conv._outputs = groups, layer.outputs
        _convert_layer(conv, layer)
        layer.function = ca.Function(f"layer{layer.number}", [ca.vertcat(*layer.symbols)],
                                     [ca.vertcat(*layer.outputs)])
    return order


def _convert_layer(conv: LayerConverter, layer: Layer) -> None:
    """Every group's output, each group after the ones of its layer it reads."""
    done: set[int] = set()

    def convert(g: Group):
        if g.row in done:
            return
        for r in g.reads:
            other = conv._groups[r]
            if other.layer is layer:
                convert(other)
        try:
            layer.outputs[g.row] = conv.group(g)
        except NotTemplated as exc:
            raise Dropped(g.gid) from exc
        done.add(g.row)

    for g in layer.groups:
        convert(g)
