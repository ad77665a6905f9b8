"""Vehicle files shipped with the package (links to configs/vehicles/)."""
