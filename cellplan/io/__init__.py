"""Readers and writers of the file formats cellplan meets: KUKA EMI, KUKA logger, CSV traces."""
