"""Formulas of the report (sympy's printed expressions) as MathML and as readable plain text.

The symbolic errata hold expressions as sympy printed them (``str(expr)``: Python syntax, e.g.
``35*pi**2*D/(8*R*h**2)`` or ``Matrix([[1, 2], [3, 4]])``). The runtime never imports sympy, so
:class:`Formula` parses that text with Python's own :mod:`ast` and renders it as presentation
MathML (which browsers display natively, offline) and as plain text with ``^``, ``·`` and
Greek letters, for the CSV and JSON files. Text that is not such an expression (a sentence) is
kept as it is.
"""

from __future__ import annotations

import ast
import html

__all__ = ["Formula", "to_mathml", "to_text"]

_GREEK = {"alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "epsilon": "ε", "zeta": "ζ",
          "eta": "η", "theta": "θ", "kappa": "κ", "lambda_": "λ", "mu": "μ", "nu": "ν", "xi": "ξ",
          "pi": "π", "rho": "ρ", "sigma": "σ", "tau": "τ", "phi": "φ", "chi": "χ", "psi": "ψ",
          "omega": "ω"}
_BINARY = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)


def _parse(text: str) -> ast.expr | None:
    """The expression tree of ``text``, or None when it is not a formula sympy would print."""
    try:
        tree = ast.parse(text.strip(), mode="eval").body
    except (SyntaxError, ValueError):
        return None
    allowed = (ast.BinOp, ast.UnaryOp, ast.Name, ast.Constant, ast.Call, ast.List, ast.Load,
               ast.USub, ast.UAdd, *_BINARY)
    for node in ast.walk(tree):
        if not isinstance(node, allowed) or (isinstance(node, ast.Constant)
                                             and not isinstance(node.value, (int, float))):
            return None
        if isinstance(node, ast.Call) and (not isinstance(node.func, ast.Name) or node.keywords):
            return None
    return tree


def _name(identifier: str) -> str:
    """A symbol's display form: Greek letters, ``EI`` and ``length`` kept, ``a1`` as ``a₁``."""
    if identifier in _GREEK:
        return _GREEK[identifier]
    head = identifier.rstrip("0123456789")
    if head and head != identifier and len(head) == 1:
        return head + identifier[len(head):].translate(str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉"))
    return identifier


def _precedence(node: ast.expr) -> int:
    if isinstance(node, ast.BinOp):
        return {ast.Add: 1, ast.Sub: 1, ast.Mult: 2, ast.Div: 2, ast.Pow: 4}[type(node.op)]
    if isinstance(node, ast.UnaryOp):
        return 3
    return 5


# ---- MathML ----------------------------------------------------------------------------------


def _mi(name: str) -> str:
    return f"<mi>{html.escape(_name(name))}</mi>"


def _fenced(inner: str) -> str:
    return f"<mrow><mo>(</mo>{inner}<mo>)</mo></mrow>"


def _ml(node: ast.expr, parent: int = 0) -> str:
    if isinstance(node, ast.Constant):
        return f"<mn>{node.value:g}</mn>" if isinstance(node.value, float) else f"<mn>{node.value}</mn>"
    if isinstance(node, ast.Name):
        return _mi(node.id)
    if isinstance(node, ast.UnaryOp):
        out = f"<mrow><mo>{'−' if isinstance(node.op, ast.USub) else '+'}</mo>{_ml(node.operand, 3)}</mrow>"
        return _fenced(out) if parent > 3 else out
    if isinstance(node, ast.List):
        return "<mrow>" + "<mo>,</mo>".join(_ml(e) for e in node.elts) + "</mrow>"
    if isinstance(node, ast.Call):
        return _call_ml(node)
    op = type(node.op)
    if op is ast.Div:
        return f"<mfrac><mrow>{_ml(node.left)}</mrow><mrow>{_ml(node.right)}</mrow></mfrac>"
    if op is ast.Pow:
        return f"<msup><mrow>{_ml(node.left, 5)}</mrow><mrow>{_ml(node.right)}</mrow></msup>"
    mine = _precedence(node)
    sign = {ast.Add: "+", ast.Sub: "−", ast.Mult: "\u2062"}[op]  # invisible times
    right = node.right
    if op is ast.Add and isinstance(right, ast.UnaryOp) and isinstance(right.op, ast.USub):
        sign, right = "−", right.operand
    out = f"<mrow>{_ml(node.left, mine)}<mo>{sign}</mo>{_ml(right, mine + (op is ast.Sub))}</mrow>"
    return _fenced(out) if mine < parent else out


def _call_ml(node: ast.Call) -> str:
    name = node.func.id
    if name in ("Matrix", "ImmutableMatrix") and len(node.args) == 1 and isinstance(node.args[0], ast.List):
        rows = [r.elts if isinstance(r, ast.List) else [r] for r in node.args[0].elts]
        body = "".join("<mtr>" + "".join(f"<mtd>{_ml(c)}</mtd>" for c in row) + "</mtr>" for row in rows)
        return f"<mrow><mo>[</mo><mtable>{body}</mtable><mo>]</mo></mrow>"
    if name == "sqrt" and len(node.args) == 1:
        return f"<msqrt>{_ml(node.args[0])}</msqrt>"
    args = "<mo>,</mo>".join(_ml(a) for a in node.args)
    return f"<mrow><mi>{html.escape(name)}</mi><mo>\u2061</mo>{_fenced(args)}</mrow>"


def to_mathml(text: str) -> str | None:
    """``text`` (a sympy-printed expression) as a ``<math>`` element, or None if it is not one.

    Parameters
    ----------
    text : str

    Returns
    -------
    str or None
    """
    tree = _parse(text)
    return None if tree is None else f"<math display='inline'>{_ml(tree)}</math>"


# ---- plain text ------------------------------------------------------------------------------


def _tx(node: ast.expr, parent: int = 0) -> str:
    if isinstance(node, ast.Constant):
        return f"{node.value:g}" if isinstance(node.value, float) else str(node.value)
    if isinstance(node, ast.Name):
        return _name(node.id)
    if isinstance(node, ast.UnaryOp):
        out = ("-" if isinstance(node.op, ast.USub) else "+") + _tx(node.operand, 3)
        return f"({out})" if parent > 3 else out
    if isinstance(node, ast.List):
        return "[" + ", ".join(_tx(e) for e in node.elts) + "]"
    if isinstance(node, ast.Call):
        name = node.func.id
        if name in ("Matrix", "ImmutableMatrix") and len(node.args) == 1 and isinstance(node.args[0], ast.List):
            rows = [r.elts if isinstance(r, ast.List) else [r] for r in node.args[0].elts]
            return "[" + "; ".join(", ".join(_tx(c) for c in row) for row in rows) + "]"
        return f"{name}(" + ", ".join(_tx(a) for a in node.args) + ")"
    op = type(node.op)
    mine = _precedence(node)
    if op is ast.Pow:
        out = f"{_tx(node.left, 5)}^{_tx(node.right, 5)}"
    else:
        sign = {ast.Add: " + ", ast.Sub: " - ", ast.Mult: "·", ast.Div: "/"}[op]
        right = node.right
        if op is ast.Add and isinstance(right, ast.UnaryOp) and isinstance(right.op, ast.USub):
            sign, right = " - ", right.operand
        tighter = op in (ast.Sub, ast.Div)
        out = f"{_tx(node.left, mine)}{sign}{_tx(right, mine + tighter)}"
    return f"({out})" if mine < parent else out


def to_text(text: str) -> str:
    """``text`` (a sympy-printed expression) as readable plain text; other text unchanged.

    Parameters
    ----------
    text : str

    Returns
    -------
    str
        e.g. ``35·π^2·D/(8·R·h^2)`` for ``35*pi**2*D/(8*R*h**2)``, ``[1, 2; 3, 4]`` for
        ``Matrix([[1, 2], [3, 4]])``.
    """
    tree = _parse(text)
    return " ".join(text.split()) if tree is None else _tx(tree)


class Formula(str):
    """A formula cell: its plain-text form as the string (CSV, JSON), its MathML for the HTML.

    Parameters
    ----------
    source : str
        The sympy-printed expression (or any text, kept as it is).
    """

    def __new__(cls, source: str) -> "Formula":
        if not isinstance(source, str):
            raise TypeError(f"source must be a str, got {type(source).__name__}")
        self = super().__new__(cls, to_text(source))
        self.mathml = to_mathml(source)
        return self

    def __html__(self) -> str:
        """The MathML (or the escaped text when the source is not a formula)."""
        return self.mathml if self.mathml is not None else html.escape(str(self))
