"""Orders components and finds algebraic loops from the connections and each FMU's declared output dependencies."""
from __future__ import annotations

from master.slave import Slave
from master.wiring import Scalar


def feedthrough(slave: Slave) -> dict[str, set[str]]:
    """Output name -> the input names it depends on directly (FMI: no dependency list means all inputs)."""
    inputs = {v.name for v in slave.md.modelVariables if v.causality == "input"}
    out: dict[str, set[str]] = {}
    listed = {u.variable.name: u for u in slave.md.outputs}
    for v in slave.md.modelVariables:
        if v.causality != "output":
            continue
        u = listed.get(v.name)
        if u is None or u.dependencies is None:
            out[v.name] = set(inputs)
        else:
            out[v.name] = {d.name for d in u.dependencies if d.causality == "input"}
    return out


def _sccs(nodes: list, edges: dict) -> list[list]:
    """Tarjan's strongly connected components, iteratively; returned in reverse topological order."""
    index: dict = {}
    low: dict = {}
    on: set = set()
    stack: list = []
    result: list[list] = []
    counter = 0
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(edges.get(root, ())))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            node, it = work[-1]
            advanced = False
            for nxt in it:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on.add(nxt)
                    work.append((nxt, iter(edges.get(nxt, ()))))
                    advanced = True
                    break
                if nxt in on:
                    low[node] = min(low[node], index[nxt])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.append(x)
                    if x == node:
                        break
                result.append(comp)
    return result


def algebraic_loops(slaves: list[Slave], names: list[str], pairs: list[tuple[Scalar, Scalar]]) -> list[list[str]]:
    """Cycles of direct feedthrough through connections, each as a readable chain of COMPONENT.VARIABLE names."""
    edges: dict[tuple[int, str], set[tuple[int, str]]] = {}
    for src, dst in pairs:
        edges.setdefault((src.slave, src.name), set()).add((dst.slave, dst.name))
    for i, s in enumerate(slaves):
        for out, ins in feedthrough(s).items():
            for inp in ins:
                edges.setdefault((i, inp), set()).add((i, out))
    nodes = sorted(edges)
    loops = []
    for comp in _sccs(nodes, edges):
        if len(comp) > 1 or comp[0] in edges.get(comp[0], ()):
            members = set(comp)
            # walk the cycle once for a readable description
            start = min(comp)
            chain, node = [start], start
            while True:
                nxt = sorted(n for n in edges[node] if n in members)[0]
                if nxt == start or nxt in chain:
                    chain.append(nxt)
                    break
                chain.append(nxt)
                node = nxt
            loops.append([f"{names[i]}.{v}" for i, v in chain])
    return loops


def loop_components(loop: list[str]) -> list[str]:
    seen: list[str] = []
    for q in loop:
        c = q.split(".", 1)[0]
        if c not in seen:
            seen.append(c)
    return seen


def step_order(n: int, pairs: list[tuple[Scalar, Scalar]], slaves: list[Slave]) -> list[int]:
    """Gauss-Seidel order: topological over component dependencies through feedthrough; cycles broken at
    components whose outputs do not depend on their inputs (they can step first on the old inputs)."""
    direct = []
    for s in slaves:
        ft = feedthrough(s)
        direct.append(any(ft.values()))
    edges: dict[int, set[int]] = {i: set() for i in range(n)}
    for src, dst in pairs:
        if src.slave != dst.slave:
            edges[src.slave].add(dst.slave)
    order: list[int] = []
    for comp in reversed(_sccs(list(range(n)), edges)):
        if len(comp) == 1:
            order.append(comp[0])
            continue
        # inside a cycle: non-feedthrough components first, then the rest in dependency order
        inner = sorted(comp, key=lambda i: (direct[i], i))
        first = [i for i in inner if not direct[i]]
        rest = [i for i in inner if direct[i]]
        sub = {i: {j for j in edges[i] if j in rest} for i in rest}
        ordered_rest = [x for c in reversed(_sccs(rest, sub)) for x in sorted(c)]
        order.extend(first + ordered_rest)
    return order
