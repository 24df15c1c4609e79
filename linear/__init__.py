"""Linear theory of cross-linked filament bundles (Coy & Gadelha 2017)."""
