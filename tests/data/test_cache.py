"""cpidlm/data/cache.py: file hashing and the fingerprint of source files."""

import hashlib

from cpidlm.data.cache import fingerprint_files, update_with_file


def test_a_file_is_hashed_whole_whatever_the_chunk_size(tmp_path):
    path = tmp_path / "f.bin"
    data = bytes(range(256)) * 41  # 10,496 bytes: not a multiple of the chunk size
    path.write_bytes(data)
    for chunk_size in (1, 1000, 1 << 20):
        digest = hashlib.sha256()
        update_with_file(digest, path, chunk_size)
        assert digest.hexdigest() == hashlib.sha256(data).hexdigest()


def test_the_fingerprint_follows_names_and_contents_not_the_order_given(tmp_path):
    folder = tmp_path / "raw"
    folder.mkdir()
    (folder / "a.csv").write_text("1,2\n")
    (folder / "b.csv").write_text("3,4\n")
    single = tmp_path / "c.csv"
    single.write_text("5,6\n")
    first = fingerprint_files([folder, single])
    assert fingerprint_files([single, folder]) == first
    (folder / "b.csv").write_text("3,5\n")  # one changed byte
    changed = fingerprint_files([folder, single])
    assert changed != first
    (folder / "b.csv").rename(folder / "d.csv")  # same bytes, another name
    assert fingerprint_files([folder, single]) not in (first, changed)
