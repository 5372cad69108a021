format: jb-book
root: book/intro
chapters:
  - file: book/01_problem
  - file: book/02_multibody
  - file: book/03_muscles
