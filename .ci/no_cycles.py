"""Fail when any two modules of eomotion import each other, directly or through others.

import-linter's layers contract keeps every layer above the ones it imports; this script keeps
the modules inside one layer free of circles too. It reads the import graph with grimp (the
library import-linter is built on), every import counted, also the ones inside functions, and
prints each circle as a chain of modules. Exit 0 without circles, 1 with.
"""

from __future__ import annotations

import sys

import grimp


def circles(graph: grimp.ImportGraph) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.find_modules_directly_imported_by(
                        child)))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
    return found


def main() -> int:
    graph = grimp.build_graph("eomotion", include_external_packages=False)
    found = circles(graph)
    for component in found:
        a, b = component[0], component[1]
        chain = graph.find_shortest_chain(importer=a, imported=b) or []
        back = graph.find_shortest_chain(importer=b, imported=a) or []
        print(f"circle of {len(component)} modules: {', '.join(component)}")
        print(f"  {' -> '.join(chain)}")
        print(f"  {' -> '.join(back)}")
    print(f"{len(graph.modules)} modules, {len(found)} circles")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
