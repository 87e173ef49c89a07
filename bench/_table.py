"""The one table printer of the benchmarks (markdown-ish, column-aligned)."""


def print_table(title, header, rows):
    """Print ``## title`` and an aligned table of *rows* (lists of cells) under *header*."""
    print(f"\n## {title}")
    w = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]
    print(" | ".join(str(h).ljust(w[i]) for i, h in enumerate(header)))
    print("-|-".join("-" * x for x in w))
    for r in rows:
        print(" | ".join(str(v).ljust(w[i]) for i, v in enumerate(r)))
