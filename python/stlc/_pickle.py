"""Unpickling of the core objects: each pickles through its source text or file format
(``__reduce__`` in the bindings names these functions), so that a worker process gets an
object equal to the one the client sent."""

from . import _stlc


def spec(text, name, params):
    """``Spec.parse`` of the pickled source text, name and ``param`` overrides."""
    return _stlc.Spec.parse(text, name=name, params=dict(params) or None)


def linear_model(kwargs):
    """``LinearModel`` from its discrete matrices and named signals."""
    return _stlc.LinearModel(**kwargs)


def predictor(text):
    """``Predictor.from_json`` of the predictor file's text."""
    return _stlc.Predictor.from_json(text)


def plant(text, origin):
    """``Plant.parse`` of the plant file's text."""
    return _stlc.Plant.parse(text, name=origin)
