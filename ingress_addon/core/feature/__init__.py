"""From a motion to its 144-D feature: the 8 keyframe events and the 18-D pose feature at each."""
