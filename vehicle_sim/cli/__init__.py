"""The simulator's own command lines: ``swarmfire sim`` (``sim``), ``swarmfire sense`` (``sense``)
and the option types they share with ``gcs`` and ``mission.cli`` (``args``).
"""
