"""What a move or a generator is worth: its metrics, energy lower bounds, the fine-grid optimum,
a scored move (:func:`~eomotion.analysis.moves.run_move`) and the step-time benchmark."""
