"""Drake systems and the designs that produce them: plants, references, trackers, abstractions."""
