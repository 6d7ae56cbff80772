"""Learning reactive environment bounds: the piecewise L1 SVM, its planes and regions, support
constraints for certificates, and projection of raw inputs onto the learned bound."""
