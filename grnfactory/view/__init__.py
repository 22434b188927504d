"""The interactive viewer (`grnfactory view`) and the prediction picture (`predict --png`)."""
