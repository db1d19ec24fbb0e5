"""The ``.. pydrake_system::`` directive of Drake's documentation, for this project's docstrings:
the YAML block (name, input_ports, output_ports) drawn as a box with the inputs on the left and
the outputs on the right, as Drake's own pages show a system."""

import yaml
from docutils import nodes
from docutils.parsers.rst import Directive


class PydrakeSystem(Directive):
    has_content = True

    def run(self):
        try:
            spec = yaml.safe_load("\n".join(self.content)) or {}
        except yaml.YAMLError as e:
            raise self.error(f"pydrake_system: malformed YAML: {e}")
        name = spec.get("name")
        if not name:
            raise self.error("pydrake_system: no name")
        ins = [str(p) for p in spec.get("input_ports") or []]
        outs = [str(p) for p in spec.get("output_ports") or []]
        width = max([len(name)] + [len(p) for p in ins]) + 2
        rows = max(len(ins), len(outs), 1)
        lines = [" " * (width + 4) + "┌" + "─" * (len(name) + 4) + "┐"]
        for k in range(rows):
            left = f"{ins[k]} →" if k < len(ins) else ""
            mid = f"  {name}  " if k == rows // 2 else " " * (len(name) + 4)
            right = f"→ {outs[k]}" if k < len(outs) else ""
            lines.append(f"{left:>{width + 3}} │{mid}│ {right}")
        lines.append(" " * (width + 4) + "└" + "─" * (len(name) + 4) + "┘")
        return [nodes.literal_block("\n".join(lines), "\n".join(lines))]


def setup(app):
    app.add_directive("pydrake_system", PydrakeSystem)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
