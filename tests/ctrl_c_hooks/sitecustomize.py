"""Moments for the Ctrl-C tests, set up in a ``python -m quadmpc`` child before any of its code runs.

tests/test_ctrl_c_moments.py puts this folder first on the child's
PYTHONPATH, so Python imports this module while it starts (``site``), and
names the moment in ``$QUADMPC_TEST_CTRL_C``:

``import:MODULE``
    When MODULE is first imported, print ``@@ctrl-c import MODULE`` on
    stderr and wait, inside an ``exec`` of a string (as a dataclass's
    creation does), until a SIGINT ends the wait.
``call:MODULE:FUNCTION`` (or ``Class.method``)
    Print ``@@ctrl-c enter`` when FUNCTION starts and ``@@ctrl-c leave
    pending=BOOL`` when it ends, normally or not; BOOL tells whether the
    command's handler had seen a SIGINT by then (the signal arrived inside).
``block:MODULE:FUNCTION``
    When FUNCTION starts, print ``@@ctrl-c block`` and wait for a SIGINT
    there, in its frame (e.g. a writer, with the staged folder half full).
``swallow:MODULE:FUNCTION``
    When FUNCTION starts, send this process a SIGINT and swallow the
    ``KeyboardInterrupt``, as CasADi does, print ``@@ctrl-c swallowed``
    and go on: only the command's handler still knows of the signal.
``ipopt``
    Give every IPOPT an iteration callback that, at its first call, prints
    ``@@ctrl-c inside IPOPT`` and waits for a SIGINT there: inside IPOPT,
    whose caller (CasADi) swallows the ``KeyboardInterrupt``.

The variable is removed once read, so the processes the child starts (a
sweep's workers) run without moments. A wait gives up after 60 s.
"""

import importlib.abc
import importlib.util
import os
import sys

_MOMENT = os.environ.pop("QUADMPC_TEST_CTRL_C", "")
_WAIT = "import time\nfor _ in range(2400):\n    time.sleep(0.025)\n"


def _say(text):
    sys.stderr.write(f"@@ctrl-c {text}\n")
    sys.stderr.flush()


def _wait_for_sigint():
    exec(_WAIT, {})  # a string exec: where CPython notes a KeyboardInterrupt


def _pending():
    from quadmpc.engine.interrupt import interrupt_pending

    return interrupt_pending()


class _OnImport(importlib.abc.MetaPathFinder):
    """Runs ``action(module)`` after MODULE's first import, or ``before()`` when it starts."""

    def __init__(self, name, action=None, before=None):
        self.name, self.action, self.before = name, action, before

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        sys.meta_path.remove(self)
        if self.before is not None:
            self.before()
        spec = importlib.util.find_spec(fullname)
        if self.action is not None and spec is not None and spec.loader is not None:
            loader, action = spec.loader, self.action

            class _Loader(importlib.abc.Loader):
                def create_module(self, spec):
                    return loader.create_module(spec)

                def exec_module(self, module):
                    loader.exec_module(module)
                    action(module)

            spec.loader = _Loader()
        return spec


def _swallow():
    import signal

    try:
        os.kill(os.getpid(), signal.SIGINT)
        _wait_for_sigint()
    except KeyboardInterrupt:
        pass
    _say("swallowed")


def _wrap(function, kind):
    def wrapper(*args, **kwargs):
        if kind == "swallow":
            _swallow()
            return function(*args, **kwargs)
        if kind == "block":
            _say("block")
            _wait_for_sigint()
            return function(*args, **kwargs)
        try:
            _say("enter")
            return function(*args, **kwargs)
        finally:
            _say(f"leave pending={_pending()}")

    return wrapper


def _patch(attribute, kind):
    def action(module):
        *path, name = attribute.split(".")  # a function of the module, or a method of one of its classes
        owner = module
        for part in path:
            owner = getattr(owner, part)
        setattr(owner, name, _wrap(getattr(owner, name), kind))

    return action


def _ipopt_callback(casadi):
    class _InsideIpopt(casadi.Callback):
        def __init__(self, nx, ng, np_):
            casadi.Callback.__init__(self)
            self.sizes, self.calls = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": np_}, 0
            self.construct("inside_ipopt", {})

        def get_n_in(self):
            return casadi.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return casadi.nlpsol_out(i)

        def get_name_out(self, i):
            return "ret"

        def get_sparsity_in(self, i):
            name = casadi.nlpsol_out(i)
            if name == "f":
                return casadi.Sparsity.scalar()
            return casadi.Sparsity.dense(self.sizes[name]) if name in self.sizes else casadi.Sparsity(0, 0)

        def eval(self, arg):
            self.calls += 1
            if self.calls == 1:
                _say("inside IPOPT")
                _wait_for_sigint()
            return [0]

    real = casadi.nlpsol
    keep = []  # a callback must outlive its solver

    def nlpsol(name, plugin, nlp, opts=None):
        opts = dict(opts or {})
        size = {k: (nlp[k].numel() if k in nlp else 0) for k in ("x", "g", "p")}
        keep.append(_InsideIpopt(size["x"], size["g"], size["p"]))
        opts["iteration_callback"] = keep[-1]
        return real(name, plugin, nlp, opts)

    casadi.nlpsol = nlpsol


def _install(moment):
    kind, _, rest = moment.partition(":")
    if kind == "import":
        sys.meta_path.insert(0, _OnImport(rest, before=lambda: (_say(f"import {rest}"), _wait_for_sigint())))
    elif kind in ("call", "block", "swallow"):
        module, _, attribute = rest.rpartition(":")
        sys.meta_path.insert(0, _OnImport(module, action=_patch(attribute, kind)))
    elif kind == "ipopt":
        sys.meta_path.insert(0, _OnImport("casadi", action=_ipopt_callback))
    elif kind:
        raise SystemExit(f"unknown QUADMPC_TEST_CTRL_C moment {moment!r}")


_install(_MOMENT)
