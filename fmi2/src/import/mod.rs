//! Importer (master side). Work in progress.
